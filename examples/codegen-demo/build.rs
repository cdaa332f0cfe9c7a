//! Generates every catalog model the emitter supports into OUT_DIR, plus a
//! registry `GENERATED` of (model file, problem constructor).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
    let root = manifest.join("..").join("..");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap_or_default());
    let mut files = Vec::new();
    // tests/models/ok holds copies of the catalog in examples/: generate once.
    for dir in ["examples", "codegen/tests/models"] {
        println!("cargo:rerun-if-changed={}", root.join(dir).display());
        if let Ok(rd) = std::fs::read_dir(root.join(dir)) {
            let mut fs: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "tgx"))
                .collect();
            fs.sort();
            files.extend(fs.into_iter().map(|f| (dir, f)));
        }
    }
    let mut all = String::new();
    let mut registry = String::from("/// A generated model's problem constructor.\npub type ProblemFn = fn(&::tgx_runtime::tgraph::Data) -> Result<::tgx_runtime::tgraph::Problem, ::tgx_runtime::tgraph::DataError>;\n/// (model file, problem constructor) of every generated model.\npub const GENERATED: &[(&str, ProblemFn)] = &[\n");
    let mut jobs = String::from("/// A generated model's job constructor (the job every front door solves).\npub type JobFn = fn(&str) -> Result<::tgx_runtime::pipeline::Job, ::tgx_runtime::tgraph::DataError>;\n/// (model file, `job_from_json`) of every generated model.\npub const JOBS: &[(&str, JobFn)] = &[\n");
    let mut skipped = String::from("/// Models the emitter does not support yet, with the reason.\npub const SKIPPED: &[(&str, &str)] = &[\n");
    for (k, (dir, f)) in files.iter().enumerate() {
        let rel = format!(
            "{dir}/{}",
            f.file_name().unwrap_or_default().to_string_lossy()
        );
        let sub = out.join(format!("m{k}"));
        let _ = std::fs::create_dir_all(&sub);
        match tgx_codegen::compile_to(f, &sub) {
            Ok(path) => {
                let module = module_of(&path);
                if rel == "examples/fast_tsp_dwell.tgx" {
                    // The binary `tgxc build` writes, over this crate's copy
                    // of the model (inner doc comments cannot be included).
                    let lib = format!("tgx_codegen_demo::catalog::m{k}::{module}");
                    let main = tgx_codegen::scaffold::main_source(&lib, "fast_tsp_dwell")
                        .replace("//!", "//");
                    let _ = std::fs::write(out.join("solve_dwell.rs"), main);
                }
                let _ = writeln!(
                    all,
                    "pub mod m{k} {{ include!({:?}); }}",
                    path.display().to_string()
                );
                let _ = writeln!(registry, "    ({rel:?}, m{k}::{module}::problem),");
                let _ = writeln!(jobs, "    ({rel:?}, m{k}::{module}::job_from_json),");
                println!("cargo:rerun-if-changed={}", f.display());
            }
            Err(e) => {
                let msg = e.to_string();
                let first = msg.lines().next().unwrap_or_default().to_string();
                let _ = writeln!(skipped, "    ({rel:?}, {first:?}),");
            }
        }
    }
    registry.push_str("];\n");
    jobs.push_str("];\n");
    skipped.push_str("];\n");
    all.push_str(&registry);
    all.push_str(&jobs);
    all.push_str(&skipped);
    let _ = std::fs::write(out.join("all.rs"), all);
}

fn module_of(path: &Path) -> String {
    path.file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned()
}
