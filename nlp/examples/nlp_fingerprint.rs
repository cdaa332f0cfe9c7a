//! Fingerprint of the NLP solvers: every validation problem × {interior
//! point, SQP with filter, SQP with l1 merit} × {trapezoidal at the
//! reference mesh, Hermite–Simpson, LGR 3}; one line each with status,
//! iterations, sub-iterations (QP iterations / factorisations) and the
//! objective to 13 digits. Compare before and after a refactoring:
//! `cargo run --release -p tgx-nlp --example nlp_fingerprint`.

use tgx_nlp::problems::{self, Validation};
use tgx_nlp::{solve, Algorithm, LineSearch, Scheme};

fn main() {
    let mut cases = problems::all().expect("validation problems build");
    cases.push(
        problems::Glider {
            tf_guess: 100.0,
            ..Default::default()
        }
        .case()
        .expect("builds"),
    );
    for (k, c) in cases.iter().enumerate() {
        let name = if k == cases.len() - 1 {
            "glider_tf100"
        } else {
            c.name
        };
        let coarse = match c.name {
            "goddard" => 25,
            "catalyst" | "glider" => 100,
            _ => 50,
        };
        for (scheme, n) in [
            (Scheme::Trapezoidal, c.reference.mesh),
            (Scheme::HermiteSimpson, coarse),
            (Scheme::Radau { degree: 3 }, coarse),
        ] {
            for (alg, ls) in [
                (Algorithm::InteriorPoint, LineSearch::Filter),
                (Algorithm::Sqp, LineSearch::Filter),
                (Algorithm::Sqp, LineSearch::Merit),
            ] {
                let mut opts = c.options(scheme, n);
                opts.algorithm = alg;
                opts.line_search = ls;
                opts.max_iter = opts.max_iter.min(400);
                match solve(c.model.as_ref(), &opts) {
                    Ok(s) => println!(
                        "{name:18} {scheme:?} N={n} {alg:?}/{ls:?}: {:?} iters {} sub {} J {:.12e} primal {:.3e}",
                        s.status, s.iterations, s.qp_iterations, s.objective, s.residuals.primal
                    ),
                    Err(e) => println!("{name:18} {scheme:?} N={n} {alg:?}/{ls:?}: error {e}"),
                }
            }
        }
    }
}
