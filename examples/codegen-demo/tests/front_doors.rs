//! One pipeline behind every front door: every catalog model with a data
//! set (`examples/*.tgx` with `examples/data/<name>.json`, discovered from
//! the directory) solved by `tgxc solve` (tape kernels) and by the binary
//! `tgxc build` writes (generated kernels, `solve-catalog` here) gives the
//! same exit code, status, verified flag and objective (to 1e-9).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `tgxc`, built next to this crate's binaries by `cargo test --workspace`.
fn tgxc() -> PathBuf {
    let own = PathBuf::from(env!("CARGO_BIN_EXE_solve-catalog"));
    let exe = own.with_file_name(format!("tgxc{}", std::env::consts::EXE_SUFFIX));
    assert!(
        exe.is_file(),
        "{} not built: run this test with `cargo test --workspace`",
        exe.display()
    );
    exe
}

struct Run {
    code: Option<i32>,
    status: String,
    verified: bool,
    objective: f64,
    log: String,
}

fn run(mut cmd: Command, out: &Path) -> Run {
    let o = cmd.arg("--out").arg(out).output().expect("runs");
    let log = format!(
        "stdout {}\nstderr {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("solution.json"))
        .unwrap_or_else(|_| panic!("no solution.json: {log}"));
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    Run {
        code: o.status.code(),
        status: v["status"].as_str().unwrap_or_default().to_string(),
        verified: v["verified"].as_bool().unwrap_or(false),
        objective: v["objective"].as_f64().unwrap_or(f64::NAN),
        log,
    }
}

#[test]
fn tgxc_solve_and_the_generated_binary_agree_on_the_catalog() {
    let jobs: Vec<&str> = tgx_codegen_demo::catalog::JOBS
        .iter()
        .map(|(m, _)| *m)
        .collect();
    let mut models: Vec<(String, PathBuf)> = std::fs::read_dir(root().join("examples"))
        .expect("examples/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "tgx"))
        .filter_map(|p| {
            let stem = p.file_stem()?.to_string_lossy().into_owned();
            let data = root().join(format!("examples/data/{stem}.json"));
            data.is_file().then_some((stem, data))
        })
        .collect();
    models.sort();
    assert!(models.len() >= 10, "{models:?}");
    let base = std::env::temp_dir().join(format!("tgx-front-doors-{}", std::process::id()));
    let mut failures = Vec::new();
    for (stem, data) in &models {
        let rel = format!("examples/{stem}.tgx");
        assert!(
            jobs.contains(&rel.as_str()),
            "{rel} has no generated code (skipped: {:?})",
            tgx_codegen_demo::catalog::SKIPPED
        );
        let mut cli = Command::new(tgxc());
        cli.arg("solve")
            .arg(root().join(&rel))
            .arg("--data")
            .arg(data)
            .arg("--quiet");
        let a = run(cli, &base.join(format!("{stem}-cli")));
        let mut bin = Command::new(env!("CARGO_BIN_EXE_solve-catalog"));
        bin.arg(&rel).arg(data).arg("--quiet");
        let b = run(bin, &base.join(format!("{stem}-bin")));
        let same = a.code == b.code
            && a.status == b.status
            && a.verified == b.verified
            && (a.objective - b.objective).abs() <= 1e-9 * (1.0 + a.objective.abs());
        eprintln!(
            "{stem}: tgxc exit {:?} {} verified {} objective {:.12}; binary exit {:?} {} verified {} objective {:.12}",
            a.code, a.status, a.verified, a.objective, b.code, b.status, b.verified, b.objective
        );
        if !same {
            failures.push(format!("{stem}:\n tgxc {}\n binary {}", a.log, b.log));
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The third front door: a model written inline with `tgraph!` solved
/// through the same library call with the same defaults. Minimum-time
/// double integrator from rest to rest over distance 1: tf = 2.
#[test]
fn macro_users_call_the_same_pipeline() {
    use tgx_codegen_demo::inline::double_integrator;
    use tgx_runtime::pipeline::{solve, Options, Verdict};
    let job = double_integrator::job_from_json("{}").expect("no data needed");
    assert!(job.judge.is_none());
    let r = solve(&job, &Options::default()).expect("solves");
    assert_eq!(r.verdict, Verdict::Solved, "{:?}", r.message);
    assert_eq!(r.exit_code(), 0);
    let tf = r.solution().phases.last().expect("a phase").tf;
    assert!((tf - 2.0).abs() < 1e-3, "tf = {tf}");
    assert!((r.objective(&job) - 2.0).abs() < 1e-3);
}
