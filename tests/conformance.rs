//! The conformance matrix (issue 18): every set form the grammar knows
//! (`tgx_lang::lower::SHAPES`, implicit sets, every `SetOp`) in label
//! spaces of dimension 1, 2 and 3, under every vertex functional
//! (`tgx_lang::lower::FUNCTIONALS`), either solves to its known optimum and
//! verifies, or `tgxc check` rejects it with an error code.
//!
//! Each cell is one city `C` of that form and a holonomic point
//! `p' = w`, `|w| <= 1`, from and back to the origin in minimum time. The
//! optimum is analytic: `2 d(0, C)` to touch the city (`W`, `D`), plus the
//! dwell for `T` and `R` (rate 1), `2 d - 10` for `tf - S[C](10)` and
//! `2 d + 1.5 - 10` for the neighbourhood score `tf - S[C](10, R[C](1), 1.5)`.
//! Shapes are placed along the first axis so `d(0, C)` is known exactly.

use std::path::PathBuf;
use std::process::Command;

/// One cell's instance: the set expression and `d(0, C)`, or why the form
/// does not exist in that dimension (then `check` must reject it).
enum Instance {
    Solve { set: String, dist: f64 },
    Reject,
}

fn vec_of(x: &[f64], d: usize) -> String {
    let v: Vec<String> = (0..d)
        .map(|k| format!("{}", x.get(k).copied().unwrap_or(0.0)))
        .collect();
    format!("[{}]", v.join(", "))
}

/// `[x0, y, y, …]` in `d` dimensions.
fn pt(x0: f64, y: f64, d: usize) -> String {
    let mut v = vec![x0];
    v.extend(std::iter::repeat_n(y, d.saturating_sub(1)));
    vec_of(&v, d)
}

fn instance(form: &str, d: usize) -> Instance {
    use Instance::*;
    let ball = |c: f64, r: f64| format!("ball({}, {r})", pt(c, 0.0, d));
    let bx = |lo: f64, hi: f64, w: f64| format!("box({}, {})", pt(lo, -w, d), pt(hi, w, d));
    match form {
        "disk" => Solve {
            set: format!("disk({}, 1)", pt(5.0, 0.0, d)),
            dist: 4.0,
        },
        "ball" => Solve {
            set: ball(5.0, 1.0),
            dist: 4.0,
        },
        "ellipse" => {
            let axes: Vec<f64> = (0..d).map(|k| if k == 0 { 2.0 } else { 1.0 }).collect();
            Solve {
                set: format!("ellipse({}, {})", pt(5.0, 0.0, d), vec_of(&axes, d)),
                dist: 3.0,
            }
        }
        "box" => Solve {
            set: bx(4.0, 6.0, 1.0),
            dist: 4.0,
        },
        "polygon" if d == 2 => Solve {
            set: "polygon([[4, -1], [6, -1], [6, 1], [4, 1]])".into(),
            dist: 4.0,
        },
        "polygon" => Reject,
        // `x >= 4` alone is unbounded: no tour can be built on it.
        "halfspace" => Reject,
        "implicit" => {
            let mut terms = vec!["(l[1] - 5)^2".to_string()];
            terms.extend((2..=d).map(|k| format!("l[{k}]^2")));
            Solve {
                set: format!("{{ {} <= 1 }}", terms.join(" + ")),
                dist: 4.0,
            }
        }
        // The far ball is listed first: the near box must be the one visited.
        "union" => Solve {
            set: format!("{} union {}", ball(20.0, 1.0), bx(4.0, 6.0, 1.0)),
            dist: 4.0,
        },
        // x in [4.5, 7] of the ball of radius 2 at 5.
        "intersect" => Solve {
            set: format!("{} intersect {}", ball(5.0, 2.0), bx(4.5, 8.0, 1.0)),
            dist: 4.5,
        },
        // The box from x = 3 without the unit ball at (3, 0, …): the
        // nearest points are (3, ±1, 0), or 4 on the line.
        "minus" => Solve {
            set: format!("{} minus {}", bx(3.0, 7.0, 2.0), ball(3.0, 1.0)),
            dist: if d == 1 { 4.0 } else { 10f64.sqrt() },
        },
        other => panic!("no conformance instance for the set form `{other}`: add one"),
    }
}

/// A cell's constraint and objective, and the optimum given the distance.
type Use = (&'static str, &'static str, fn(f64) -> f64);

/// The uses of a functional in the matrix (each of its forms).
fn functional(f: &str) -> Vec<Use> {
    match f {
        "W" => vec![("W[C] = 1", "tf", |d| 2.0 * d)],
        "D" => vec![("D[C] >= 2", "tf", |d| 2.0 * d)],
        "T" => vec![("T[C] >= 1.5", "tf", |d| 2.0 * d + 1.5)],
        "R" => vec![("R[C](1) >= 1.5", "tf", |d| 2.0 * d + 1.5)],
        "S" => vec![
            ("tf <= 100", "tf - S[C](10)", |d| 2.0 * d - 10.0),
            // The score is earned only with the return at its threshold.
            ("tf <= 100", "tf - S[C](10, R[C](1), 1.5)", |d| {
                2.0 * d + 1.5 - 10.0
            }),
        ],
        other => panic!("no conformance objective for the functional `{other}`: add one"),
    }
}

fn model(set: &str, d: usize, constraint: &str, objective: &str) -> String {
    let speed: Vec<String> = (1..=d).map(|k| format!("w[{k}]^2")).collect();
    let zero = vec_of(&[], d);
    format!(
        "problem conformance\n\
         time t in [0, tf], tf free in [0, 100]\n\
         state p[{d}]\n\
         control w[{d}]\n\
         label l[{d}] = p\n\
         dynamics {{ p' = w }}\n\
         path {{ {speed} <= 1 }}\n\
         city C = {set}\n\
         subject to {{\n  {constraint};\n  l(t0) = {zero};\n  l(tf) = {zero};\n}}\n\
         minimize {objective}\n",
        speed = speed.join(" + "),
    )
}

fn tgxc(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tgxc"))
        .args(args)
        .output()
        .expect("run tgxc")
}

#[test]
fn every_set_form_dimension_and_functional_solves_or_is_rejected() {
    let mut forms: Vec<String> = tgx_lang::lower::SHAPES
        .iter()
        .map(|s| s.to_string())
        .collect();
    forms.push("implicit".into());
    forms.extend(
        tgx_lang::ast::SetOp::ALL
            .iter()
            .map(|o| o.as_str().to_string()),
    );
    let dir: PathBuf =
        std::env::temp_dir().join(format!("tgxc-conformance-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut failures = Vec::new();
    let mut table = Vec::new();
    for form in &forms {
        for d in 1..=3 {
            for (f, v, (constraint, objective, optimum)) in
                tgx_lang::lower::FUNCTIONALS.iter().flat_map(|f| {
                    functional(f)
                        .into_iter()
                        .enumerate()
                        .map(move |(v, u)| (f, v, u))
                })
            {
                let cell = format!("{form} {d}D {f} ({objective})");
                let file = dir.join(format!("{form}_{d}_{f}{v}.tgx"));
                let (set, expect) = match instance(form, d) {
                    Instance::Solve { set, dist } => (set, Some(optimum(dist))),
                    Instance::Reject => {
                        // The form written as it would be in 2D.
                        let set = match form.as_str() {
                            "polygon" => "polygon([[4, -1], [6, -1], [6, 1], [4, 1]])".into(),
                            "halfspace" => format!("halfspace({}, -4)", pt(-1.0, 0.0, d)),
                            other => panic!("no rejected instance of `{other}`"),
                        };
                        (set, None)
                    }
                };
                std::fs::write(&file, model(&set, d, constraint, objective)).expect("write model");
                let check = tgxc(&["check".as_ref(), file.as_os_str()]);
                let check_err = String::from_utf8_lossy(&check.stderr).to_string();
                let Some(want) = expect else {
                    let coded = check_err.contains("error[E");
                    if check.status.success() || !coded {
                        failures.push(format!("{cell}: `check` must reject `{set}` with an error code; it said:\n{check_err}"));
                    }
                    table.push(format!("{cell}: rejected at check"));
                    continue;
                };
                if !check.status.success() {
                    failures.push(format!(
                        "{cell}: `check` rejected a supported form:\n{check_err}"
                    ));
                    continue;
                }
                let out = dir.join(format!("{form}_{d}_{f}{v}"));
                let run = tgxc(&[
                    "solve".as_ref(),
                    file.as_os_str(),
                    "--out".as_ref(),
                    out.as_os_str(),
                    "--quiet".as_ref(),
                    "--time-limit".as_ref(),
                    "60".as_ref(),
                ]);
                let text = std::fs::read_to_string(out.join("solution.json")).unwrap_or_default();
                let sol: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
                let verified = sol["verified"].as_bool().unwrap_or(false);
                let j = sol["objective"].as_f64().unwrap_or(f64::NAN);
                let ok = run.status.code() == Some(0)
                    && verified
                    && (j - want).abs() <= 2e-3 * (1.0 + want.abs());
                table.push(format!(
                    "{cell}: objective {j:.6} (optimum {want:.6}), exit {:?}, verified {verified}",
                    run.status.code()
                ));
                if !ok {
                    failures.push(format!(
                        "{cell}: `{set}`: exit {:?}, verified {verified}, objective {j} against {want}\n{}",
                        run.status.code(),
                        String::from_utf8_lossy(&run.stderr)
                    ));
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{}", table.join("\n"));
    assert!(
        failures.is_empty(),
        "{} of {} cells fail:\n{}",
        failures.len(),
        table.len(),
        failures.join("\n")
    );
}
