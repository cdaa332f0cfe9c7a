//! Entry points that write files: [`compile`] for `build.rs`,
//! [`build_crate`] for `tgxc build`, and [`cli_build`], the `build`
//! subcommand itself.

use crate::{emit, Error};
use std::path::{Path, PathBuf};
use tgx_lang::{diag, ir, lower, parse};

/// Parses and checks a model's source; errors are the diagnostics.
pub fn check_source(src: &str) -> Result<ir::Model, Vec<tgx_lang::Diagnostic>> {
    let file = parse::parse_str(src)?;
    let lowered = lower::lower(&file, None);
    match lowered.model {
        Some(m) => Ok(m),
        None => Err(lowered.diags.into_iter().filter(|d| d.is_error()).collect()),
    }
}

/// Parses and checks a model's source; errors rendered against `file_name`.
pub fn model_from_source(file_name: &str, src: &str) -> Result<ir::Model, Error> {
    check_source(src).map_err(|d| Error::Model(diag::render(&d, file_name, src)))
}

/// Reads, parses and checks a model file.
pub fn load_model(path: impl AsRef<Path>) -> Result<ir::Model, Error> {
    let path = path.as_ref();
    let src = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })?;
    model_from_source(&path.display().to_string(), &src)
}

fn write(path: &Path, text: &str) -> Result<(), Error> {
    std::fs::write(path, text).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })
}

/// Generates the model's module into `out_dir/<module>.rs` and returns that path.
pub fn compile_to(
    model_path: impl AsRef<Path>,
    out_dir: impl AsRef<Path>,
) -> Result<PathBuf, Error> {
    let m = load_model(model_path.as_ref())?;
    let src = emit::model_source(&m)?;
    let out = out_dir
        .as_ref()
        .join(format!("{}.rs", emit::module_name(&m)));
    write(&out, &src)?;
    Ok(out)
}

/// For `build.rs`: generates the model's module into `$OUT_DIR/<module>.rs`
/// (include it with `include!(concat!(env!("OUT_DIR"), "/<module>.rs"))`)
/// and asks Cargo to rerun when the model changes.
pub fn compile(model_path: impl AsRef<Path>) -> Result<PathBuf, Error> {
    let out_dir = std::env::var_os("OUT_DIR").ok_or_else(|| {
        Error::Internal("OUT_DIR is not set: call tgx_codegen::compile from build.rs".into())
    })?;
    println!("cargo:rerun-if-changed={}", model_path.as_ref().display());
    compile_to(model_path, PathBuf::from(out_dir))
}

/// Where the generated crate finds `tgx-runtime`: this workspace's copy.
fn runtime_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("runtime")
}

fn toml_str(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if c.is_control() => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// Writes a self-contained Cargo crate for the model into `out_dir`: a
/// library (`src/lib.rs`: the generated module, re-exported) and a binary
/// (`src/main.rs`: reads a JSON data file, builds the problem and prints its
/// summary). Refuses a non-empty `out_dir` unless `overwrite`; writes
/// nothing outside `out_dir`.
pub fn build_crate(
    model_path: impl AsRef<Path>,
    out_dir: impl AsRef<Path>,
    overwrite: bool,
) -> Result<(), Error> {
    let model_path = model_path.as_ref();
    let dir = out_dir.as_ref();
    let m = load_model(model_path)?;
    let src = emit::model_source(&m)?;
    let io = |p: &Path| {
        let p = p.display().to_string();
        move |source| Error::Io { path: p, source }
    };
    if dir.exists() {
        let non_empty = std::fs::read_dir(dir).map_err(io(dir))?.next().is_some();
        if non_empty && !overwrite {
            return Err(Error::NotEmpty(dir.display().to_string()));
        }
    }
    std::fs::create_dir_all(dir.join("src")).map_err(io(dir))?;
    let module = emit::module_name(&m);
    let crate_name = format!("tgx-model-{}", module.replace('_', "-").trim_matches('-'));
    let runtime = runtime_path();
    let runtime = runtime.canonicalize().unwrap_or(runtime);
    write(
        &dir.join("Cargo.toml"),
        &format!(
            "[package]\nname = {}\nversion = \"0.1.0\"\nedition = \"2021\"\npublish = false\n\n\
             [dependencies]\ntgx-runtime = {{ path = {} }}\n\n\
             # A crate of its own, even when written inside another workspace.\n[workspace]\n",
            toml_str(&crate_name),
            toml_str(&runtime.display().to_string())
        ),
    )?;
    write(
        &dir.join("src").join("lib.rs"),
        &format!("{src}\npub use {module}::*;\n"),
    )?;
    let lib = crate_name.replace('-', "_");
    write(
        &dir.join("src").join("main.rs"),
        &main_source(&lib, &m.name),
    )?;
    if let Ok(text) = std::fs::read_to_string(model_path) {
        write(&dir.join("model.tgx"), &text)?;
    }
    Ok(())
}

fn main_source(lib: &str, model: &str) -> String {
    format!(
        r#"//! Reads a data file and builds the `{model}` problem.
//! Usage: cargo run --release -- DATA.json

fn main() {{
    let Some(path) = std::env::args().nth(1) else {{
        eprintln!("usage: {{}} DATA.json", env!("CARGO_PKG_NAME"));
        std::process::exit(2);
    }};
    let text = match std::fs::read_to_string(&path) {{
        Ok(t) => t,
        Err(e) => {{
            eprintln!("error: {{path}}: {{e}}");
            std::process::exit(1);
        }}
    }};
    let problem = match {lib}::problem_from_json(&text) {{
        Ok(p) => p,
        Err(e) => {{
            eprintln!("error: {{path}}: {{e}}");
            std::process::exit(1);
        }}
    }};
    println!("problem {{}}", problem.name);
    println!(
        "  nx = {{}}, nu = {{}}, np = {{}}, nv = {{}}, ne = {{}}",
        problem.nx(),
        problem.nu(),
        problem.np(),
        problem.nv(),
        problem.ne()
    );
    for s in &problem.sets {{
        println!("  {{:?}} {{}}: {{}} member(s)", s.role, s.name, s.members.len());
    }}
    println!("  functionals: {{}}", problem.functionals.len());
    println!("  integrals: {{}}", problem.integrals.len());
    println!("  path functions: {{}}", problem.path.len());
    println!("  endpoint rows: {{}} (objective + {{}} constraints)", problem.endpoint.names.len(), problem.endpoint.names.len().saturating_sub(1));
}}
"#
    )
}

/// `tgxc build MODEL.tgx -o DIR [--force]`; returns the exit code.
pub fn cli_build(args: &[String]) -> i32 {
    let mut model = None;
    let mut out = None;
    let mut force = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "-o" | "--out" => out = it.next().cloned(),
            "-f" | "--force" => force = true,
            s if s.starts_with('-') => {
                eprintln!(
                    "error: unknown option `{s}`\nusage: tgxc build MODEL.tgx -o DIR [--force]"
                );
                return 2;
            }
            s => model = Some(s.to_string()),
        }
    }
    let (Some(model), Some(out)) = (model, out) else {
        eprintln!("usage: tgxc build MODEL.tgx -o DIR [--force]");
        return 2;
    };
    match build_crate(&model, &out, force) {
        Ok(()) => {
            println!("wrote crate to {out} (cd {out} && cargo run --release -- DATA.json)");
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}
