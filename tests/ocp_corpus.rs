//! Textbook optimal control problems written in `.tgx`
//! (`tests/models/ocp/*.tgx`, discovered from the directory) solved by
//! `tgxc solve` under every collocation scheme (the default, trapezoidal,
//! Hermite–Simpson, piecewise-constant, LGR of degree 3): each must end converged
//! and verified (exit 0) at its known optimum. The optimum and the
//! tolerance are the model file's first line: `// expect: objective V rel R`.
//! A second line `// gap: SCHEME ... (why)` names schemes that may end
//! without a verified answer (a known gap, stated in the README); even
//! there, a verified answer must lie within the tolerance, and no answer
//! may be verified below the optimum (a discretisation exploited).
//! A line `// hamiltonian: V dev D` (anywhere in the header) states the
//! Hamiltonian's value (`V` a number, or `constant` when it is not known
//! in closed form) and the largest relative deviation `D` of the
//! `"costates"` section (`docs/SOLUTION_FORMAT.md`) on a verified answer;
//! a number `V` must also be the mean to within `D · max(|V|, scale)`
//! (`scale`: the size of the Hamiltonian's terms).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The optimum, its tolerance and the schemes of a `// gap:` line.
fn expectation(model: &Path) -> (f64, f64, Vec<String>) {
    let text = std::fs::read_to_string(model).expect("model");
    let mut lines = text.lines();
    let line = lines.next().unwrap_or_default();
    let words: Vec<&str> = line.split_whitespace().collect();
    let (v, r) = match words[..] {
        ["//", "expect:", "objective", v, "rel", r] => {
            (v.parse().expect("optimum"), r.parse().expect("tolerance"))
        }
        _ => panic!(
            "{}: first line must be `// expect: objective V rel R`",
            model.display()
        ),
    };
    let gaps = lines
        .next()
        .and_then(|l| l.strip_prefix("// gap: "))
        .map(|l| {
            l.split_whitespace()
                .take_while(|w| !w.starts_with('('))
                .map(String::from)
                .collect()
        })
        .unwrap_or_default();
    (v, r, gaps)
}

/// The `// hamiltonian: V dev D` line: `(Some(V) or None, D)`.
fn hamiltonian_expectation(model: &Path) -> Option<(Option<f64>, f64)> {
    let text = std::fs::read_to_string(model).expect("model");
    let line = text
        .lines()
        .take_while(|l| l.starts_with("//"))
        .find_map(|l| l.strip_prefix("// hamiltonian: "))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    match words[..] {
        [v, "dev", d, ..] => Some((v.parse().ok(), d.parse().expect("deviation"))),
        _ => panic!("{}: `// hamiltonian: V dev D`", model.display()),
    }
}

/// What is wrong with the `"costates"` section against the expectation
/// (`None`: nothing), and the figures for the log.
fn hamiltonian_failure(
    v: &serde_json::Value,
    want: Option<(Option<f64>, f64)>,
) -> (Option<String>, String) {
    let h = &v["costates"]["hamiltonian"];
    let (mean, rel) = (h["mean"].as_f64(), h["relative_deviation"].as_f64());
    let figures = format!(
        "H mean {:?}, relative deviation {:?}, expected {} {}",
        mean, rel, h["expected_kind"], h["expected"]
    );
    let Some((value, dev)) = want else {
        return (None, figures);
    };
    let (Some(mean), Some(rel)) = (mean, rel) else {
        return (Some(format!("no Hamiltonian: {}", h["error"])), figures);
    };
    if rel > dev {
        return (
            Some(format!("relative deviation {rel:.2e} > {dev:e}")),
            figures,
        );
    }
    if let Some(x) = value {
        let scale = h["scale"].as_f64().unwrap_or(0.0);
        if (mean - x).abs() > dev * x.abs().max(scale) {
            return (Some(format!("mean {mean} is not {x}")), figures);
        }
        if let Some(e) = h["expected"].as_f64() {
            if (e - x).abs() > 1e-9 * x.abs().max(1.0) {
                return (Some(format!("expected {e}, the file says {x}")), figures);
            }
        }
    }
    (None, figures)
}

#[test]
fn textbook_problems_verify_at_their_optimum_under_every_scheme() {
    let dir = root().join("tests/models/ocp");
    let mut models: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("corpus")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "tgx"))
        .collect();
    models.sort();
    assert!(models.len() >= 4);
    let mut failures = Vec::new();
    for model in &models {
        let (optimum, rel, gaps) = expectation(model);
        let hamiltonian = hamiltonian_expectation(model);
        let maximize = std::fs::read_to_string(model)
            .unwrap_or_default()
            .lines()
            .any(|l| l.trim_start().starts_with("maximize"));
        for scheme in [
            None,
            Some("trapezoidal"),
            Some("hermite-simpson"),
            Some("piecewise-constant"),
            Some("lgr"),
        ] {
            let name = model.file_stem().unwrap_or_default().to_string_lossy();
            let out = std::env::temp_dir().join(format!(
                "tgxc-ocp-{}-{name}-{}",
                std::process::id(),
                scheme.unwrap_or("default")
            ));
            let mut cmd = Command::new(env!("CARGO_BIN_EXE_tgxc"));
            cmd.arg("solve")
                .arg(model)
                .arg("--out")
                .arg(&out)
                .arg("--quiet");
            if let Some(s) = scheme {
                cmd.args(["--scheme", s]);
            }
            let o = cmd.output().expect("tgxc runs");
            let text = std::fs::read_to_string(out.join("solution.json")).unwrap_or_default();
            let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
            let objective = v["objective"].as_f64().unwrap_or(f64::NAN);
            let err = (objective - optimum).abs() / optimum.abs().max(1.0);
            let line = format!(
                "{name} [{}]: exit {:?}, status {}, verified {}, objective {objective:.9} (optimum {optimum}, rel. error {err:.1e})",
                scheme.unwrap_or("default"),
                o.status.code(),
                v["status"],
                v["verified"]
            );
            let (h_fail, h_figures) = hamiltonian_failure(&v, hamiltonian);
            eprintln!("{line}; {h_figures}");
            // The default scheme of these (direct-strategy, no cities)
            // models is piecewise-constant (then a Hermite-Simpson re-solve
            // kept only when it verifies better).
            let gap = gaps
                .iter()
                .any(|g| g == scheme.unwrap_or("piecewise-constant"));
            let verified = v["verified"] == true;
            // Better than the optimum (below it when minimising, above
            // when maximising) by more than the tolerance: exploited.
            let slack = rel * optimum.abs().max(1.0);
            let below = verified
                && if maximize {
                    objective > optimum + slack
                } else {
                    objective < optimum - slack
                };
            let ok = match o.status.code() {
                Some(0) => err <= rel,
                Some(3 | 5) if gap => !below,
                _ => false,
            };
            if !ok || below {
                failures.push(format!("{line}\n{}", String::from_utf8_lossy(&o.stderr)));
            }
            // The Hamiltonian of a converged, verified answer (information
            // only for the exit code; asserted here). Not at an iteration or
            // time limit (exit 5): the multipliers of an unconverged iterate
            // are not stationary, so its costates need not be either.
            if let (Some(0), Some(why)) = (o.status.code(), h_fail) {
                failures.push(format!("{line}: hamiltonian: {why} ({h_figures})"));
            }
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
