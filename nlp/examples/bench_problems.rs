//! Solve the validation problems and print wall time, iterations and
//! objective per run — the Rust side of `bench/compare_runtime.py`.
//!
//! ```text
//! cargo run --release -p tgx-runtime --example bench_problems -- [--json]
//!     [--problem NAME] [--scheme trap|hs|lgrK] [--n N] [--glider-tf TF]
//!     [--repeat R] [--max-iter M] [--merit] [--verbose]
//!     [--algorithm sqp|ipm] [--ipm]
//! ```
//!
//! `--algorithm ipm` (or `--ipm`) solves with the interior-point algorithm
//! ([`tgx_nlp::Algorithm::InteriorPoint`]); the default is the SQP.
//!
//! Without `--problem` every validation problem is solved with the given
//! scheme (default trapezoidal) at its reference mesh (COPS N, else 100),
//! unless `--n` is given. With `--repeat R` each solve runs R times and the
//! fastest wall time is reported.

use std::time::Instant;

use tgx_nlp::problems::{self, Validation};
use tgx_nlp::{solve, Scheme};

struct Args {
    json: bool,
    problem: Option<String>,
    scheme: Scheme,
    scheme_name: String,
    n: Option<usize>,
    glider_tf: f64,
    repeat: usize,
    max_iter: Option<usize>,
    merit: bool,
    verbose: bool,
    algorithm: tgx_nlp::Algorithm,
}

fn parse_scheme(s: &str) -> Option<Scheme> {
    match s {
        "trap" => Some(Scheme::Trapezoidal),
        "hs" => Some(Scheme::HermiteSimpson),
        _ => s
            .strip_prefix("lgr")
            .and_then(|k| k.parse().ok())
            .map(|degree| Scheme::Radau { degree }),
    }
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        json: false,
        problem: None,
        scheme: Scheme::Trapezoidal,
        scheme_name: "trap".into(),
        n: None,
        glider_tf: 1.0,
        repeat: 1,
        max_iter: None,
        merit: false,
        verbose: false,
        algorithm: tgx_nlp::Algorithm::Sqp,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match arg.as_str() {
            "--json" => a.json = true,
            "--verbose" => a.verbose = true,
            "--merit" => a.merit = true,
            "--ipm" => a.algorithm = tgx_nlp::Algorithm::InteriorPoint,
            "--algorithm" => {
                a.algorithm = match value("--algorithm")?.as_str() {
                    "sqp" => tgx_nlp::Algorithm::Sqp,
                    "ipm" => tgx_nlp::Algorithm::InteriorPoint,
                    other => return Err(format!("unknown algorithm `{other}` (sqp|ipm)")),
                }
            }
            "--problem" => a.problem = Some(value("--problem")?),
            "--scheme" => {
                let s = value("--scheme")?;
                a.scheme = parse_scheme(&s).ok_or(format!("unknown scheme `{s}`"))?;
                a.scheme_name = s;
            }
            "--n" => a.n = Some(value("--n")?.parse().map_err(|e| format!("--n: {e}"))?),
            "--glider-tf" => {
                a.glider_tf = value("--glider-tf")?
                    .parse()
                    .map_err(|e| format!("--glider-tf: {e}"))?
            }
            "--repeat" => {
                a.repeat = value("--repeat")?
                    .parse()
                    .map_err(|e| format!("--repeat: {e}"))?
            }
            "--max-iter" => {
                a.max_iter = Some(
                    value("--max-iter")?
                        .parse()
                        .map_err(|e| format!("--max-iter: {e}"))?,
                )
            }
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    Ok(a)
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("bench_problems: {e}");
            std::process::exit(2);
        }
    };
    let names: Vec<&str> = match &args.problem {
        Some(p) => match problems::NAMES.iter().find(|n| **n == p.as_str()) {
            Some(n) => vec![*n],
            None => {
                eprintln!(
                    "bench_problems: unknown problem `{p}`; known: {:?}",
                    problems::NAMES
                );
                std::process::exit(2);
            }
        },
        None => problems::NAMES.to_vec(),
    };
    let mut rows = Vec::new();
    for name in names {
        let case = if name == problems::Glider::NAME {
            problems::Glider {
                tf_guess: args.glider_tf,
                ..Default::default()
            }
            .case()
        } else {
            match problems::by_name(name) {
                Some(c) => c,
                None => continue,
            }
        };
        let case = match case {
            Ok(c) => c,
            Err(e) => {
                eprintln!("{name}: cannot build: {e}");
                continue;
            }
        };
        let n = args.n.unwrap_or(case.reference.mesh);
        let mut opts = case.options(args.scheme, n);
        opts.verbose = args.verbose;
        opts.algorithm = args.algorithm;
        if args.merit {
            opts.line_search = tgx_nlp::LineSearch::Merit;
        }
        if let Some(m) = args.max_iter {
            opts.max_iter = m;
        }
        let mut best: Option<(f64, serde_json::Value)> = None;
        for _ in 0..args.repeat.max(1) {
            let start = Instant::now();
            let res = solve(case.model.as_ref(), &opts);
            let wall = start.elapsed().as_secs_f64();
            let row = match &res {
                Ok(sol) => serde_json::json!({
                    "problem": name, "scheme": args.scheme_name, "n": n,
                    "status": format!("{:?}", sol.status),
                    "iterations": sol.iterations, "qp_iterations": sol.qp_iterations,
                    "objective": sol.objective,
                    "reference_objective": case.reference.objective(case.reference.trapezoidal),
                    "primal": sol.residuals.primal, "dual": sol.residuals.dual,
                    "wall": wall,
                }),
                Err(e) => serde_json::json!({
                    "problem": name, "scheme": args.scheme_name, "n": n,
                    "status": "Error", "error": e.to_string(), "wall": wall,
                }),
            };
            if best.as_ref().is_none_or(|(w, _)| wall < *w) {
                best = Some((wall, row));
            }
        }
        if let Some((_, row)) = best {
            if !args.json {
                println!(
                    "{:18} {:5} N={:<5} {:18} it={:<5} J={:<16} wall={:.4}s {}",
                    name,
                    args.scheme_name,
                    n,
                    row["status"].as_str().unwrap_or("?"),
                    row["iterations"],
                    row["objective"],
                    row["wall"].as_f64().unwrap_or(f64::NAN),
                    row.get("error").and_then(|e| e.as_str()).unwrap_or("")
                );
            }
            rows.push(row);
        }
    }
    if args.json {
        println!("{}", serde_json::Value::Array(rows));
    }
}
