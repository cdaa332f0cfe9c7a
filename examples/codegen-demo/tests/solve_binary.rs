//! The binary `tgxc build` writes (compiled here as `solve-dwell`): exit
//! codes and output on a small data set and on bad data.

use std::process::Command;

#[test]
fn generated_binary_solves_and_reports() {
    let exe = env!("CARGO_BIN_EXE_solve-dwell");
    let base = std::env::temp_dir().join(format!("tgx-solve-dwell-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).expect("temp dir");
    // One unit square, dwell 1: the optimum is tf = 1.
    let data = base.join("one.json");
    std::fs::write(
        &data,
        r#"{"verts": [[[0,0],[1,0],[1,1],[0,1]]], "tau": [1]}"#,
    )
    .expect("data");
    let sol = base.join("solution");
    let run = Command::new(exe)
        .arg(&data)
        .arg("-o")
        .arg(&sol)
        .output()
        .expect("binary runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&run.stderr));
    // The summary line of `tgxc solve`, with the NLP status.
    assert!(
        stdout.starts_with("fast_tsp_dwell: verified (sequenced strategy, NLP status "),
        "{stdout}"
    );
    assert_eq!(run.status.code(), Some(0));
    let json = std::fs::read_to_string(sol.join("solution.json")).expect("solution.json");
    let v: serde_json::Value = serde_json::from_str(&json).expect("json");
    assert_eq!(v["verified"], true, "{json}");
    let objective = v["objective"].as_f64().expect("objective");
    assert!((1.0 - 1e-6..1.0 + 1e-3).contains(&objective), "{objective}");
    assert!(sol.join("route.svg").is_file() && sol.join("trajectory.csv").is_file());

    // Data errors: exit code 1, the item named.
    std::fs::write(&data, r#"{"verts": [[[0,0],[1,0]]], "tau": [1, 2]}"#).expect("data");
    let run = Command::new(exe).arg(&data).output().expect("binary runs");
    assert_eq!(run.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&run.stderr).contains("tau"));
    let run = Command::new(exe)
        .arg(base.join("missing.json"))
        .output()
        .expect("runs");
    assert_eq!(run.status.code(), Some(1));
    // Usage errors: 2.
    let run = Command::new(exe).output().expect("runs");
    assert_eq!(run.status.code(), Some(2));
    let run = Command::new(exe)
        .args(["a.json", "--step", "-1"])
        .output()
        .expect("runs");
    assert_eq!(run.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&base);
}
