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

/// How the crate written by [`build_crate_with`] depends on `tgx-runtime`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RuntimeDep {
    /// A path dependency on a tgx workspace's `runtime/` when one is found
    /// (an ancestor of the output directory holding `runtime/Cargo.toml`
    /// of `tgx-runtime`, else the workspace this `tgx-codegen` was built
    /// in, if it still exists), written relative to the output directory;
    /// otherwise [`RuntimeDep::Version`] of this `tgx-codegen`'s version.
    Auto,
    /// A path dependency on this `runtime/` directory, written relative to
    /// the output directory.
    Path(PathBuf),
    /// A registry dependency, e.g. `"0.1"`.
    Version(String),
}

/// Options of [`build_crate_with`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CrateOptions {
    /// Write into a non-empty directory.
    pub overwrite: bool,
    pub runtime: RuntimeDep,
}

impl Default for CrateOptions {
    fn default() -> Self {
        CrateOptions {
            overwrite: false,
            runtime: RuntimeDep::Auto,
        }
    }
}

/// The runtime directory of the workspace this crate was built in.
fn build_workspace_runtime() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("runtime")
}

fn is_runtime_dir(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("Cargo.toml"))
        .map(|t| t.lines().any(|l| l.trim() == "name = \"tgx-runtime\""))
        .unwrap_or(false)
}

/// `to` relative to the directory `from` (both absolute and canonical).
fn relative_path(from: &Path, to: &Path) -> PathBuf {
    let (f, t): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c.as_os_str());
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

/// The `tgx-problem = …` and (optional) `tgx-runtime = …` dependency lines
/// and, for a path dependency, the runtime's workspace root (whose
/// `Cargo.lock` pins its dependencies). `tgx-problem` is the runtime
/// directory's sibling `problem/` (the workspace layout) at the same version.
fn runtime_dependency(dir: &Path, dep: &RuntimeDep) -> (String, Option<PathBuf>) {
    let lines = |problem: String, runtime: String| {
        format!("tgx-problem = {problem}\ntgx-runtime = {runtime}")
    };
    let version = |v: &str| {
        lines(
            toml_str(v),
            format!("{{ version = {}, optional = true }}", toml_str(v)),
        )
    };
    let own = concat!(
        env!("CARGO_PKG_VERSION_MAJOR"),
        ".",
        env!("CARGO_PKG_VERSION_MINOR")
    );
    let path = match dep {
        RuntimeDep::Version(v) => return (version(v), None),
        RuntimeDep::Path(p) => Some(p.clone()),
        RuntimeDep::Auto => dir
            .ancestors()
            .map(|a| a.join("runtime"))
            .find(|r| is_runtime_dir(r))
            .or_else(|| Some(build_workspace_runtime()).filter(|r| is_runtime_dir(r))),
    };
    let Some(path) = path.and_then(|p| p.canonicalize().ok()) else {
        return (version(own), None);
    };
    let Some(root) = path.parent().map(Path::to_path_buf) else {
        return (version(own), None);
    };
    // TOML strings take `/` on every platform.
    let rel = |p: &Path| relative_path(dir, p).to_string_lossy().replace('\\', "/");
    let problem = root.join("problem");
    let problem = match problem.canonicalize() {
        Ok(p) => format!("{{ path = {} }}", toml_str(&rel(&p))),
        Err(_) => toml_str(own),
    };
    (
        lines(
            problem,
            format!("{{ path = {}, optional = true }}", toml_str(&rel(&path))),
        ),
        Some(root),
    )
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

/// [`build_crate_with`] with `tgx-runtime` found as [`RuntimeDep::Auto`].
pub fn build_crate(
    model_path: impl AsRef<Path>,
    out_dir: impl AsRef<Path>,
    overwrite: bool,
) -> Result<(), Error> {
    build_crate_with(
        model_path,
        out_dir,
        &CrateOptions {
            overwrite,
            runtime: RuntimeDep::Auto,
        },
    )
}

/// Writes a self-contained Cargo crate for the model into `out_dir`:
///
/// * `Cargo.toml`: the crate (its own `[workspace]`), depending on
///   `tgx-runtime` as `opts.runtime` says (a path relative to `out_dir`, or
///   a version) (the only dependency);
/// * `Cargo.lock`: for a path dependency, a copy of the runtime's
///   workspace lockfile when there is one (Cargo drops the entries the
///   crate does not need on the first build; the pinned versions make
///   `cargo build --offline` work where the workspace builds);
/// * `src/lib.rs`: the generated module, re-exported;
/// * `src/main.rs`: `DATA.json [-o DIR] [--step H] …` — reads the data and
///   runs `tgx_runtime::pipeline::binary_main`: the pipeline, defaults,
///   files and exit codes of `tgxc solve`;
/// * `model.tgx`: a copy of the model.
///
/// Refuses a non-empty `out_dir` unless `opts.overwrite`; writes nothing
/// outside `out_dir`.
pub fn build_crate_with(
    model_path: impl AsRef<Path>,
    out_dir: impl AsRef<Path>,
    opts: &CrateOptions,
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
        if non_empty && !opts.overwrite {
            return Err(Error::NotEmpty(dir.display().to_string()));
        }
    }
    std::fs::create_dir_all(dir.join("src")).map_err(io(dir))?;
    let abs = dir.canonicalize().map_err(io(dir))?;
    let module = emit::module_name(&m);
    let crate_name = format!("tgx-model-{}", module.replace('_', "-").trim_matches('-'));
    let (runtime, root) = runtime_dependency(&abs, &opts.runtime);
    write(
        &dir.join("Cargo.toml"),
        &format!(
            "# Written by `tgxc build` from model `{model}`.\n\
             [package]\nname = {name}\nversion = \"0.1.0\"\nedition = \"2021\"\npublish = false\n\n\
             [dependencies]\n\
             # The problem description the generated module is written against\n\
             # (light: builds in seconds) and the solver the binary runs.\n\
             # Paths relative to this directory (`tgxc build --runtime-path DIR`)\n\
             # or registry versions (`tgxc build --runtime-version 0.1`).\n\
             {runtime}\n\n\
             [features]\n\
             # The solver (`tgx-runtime`): the binary needs it. The library alone\n\
             # (`cargo build --lib --no-default-features`) is the generated\n\
             # module over `tgx-problem`.\n\
             default = [\"solver\"]\n\
             solver = [\"dep:tgx-runtime\"]\n\n\
             [[bin]]\nname = {name}\npath = \"src/main.rs\"\nrequired-features = [\"solver\"]\n\n\
             # The solver is slow unoptimised: optimise dependencies in debug builds.\n\
             [profile.dev.package.\"*\"]\nopt-level = 2\n\n\
             # A crate of its own, even when written inside another workspace.\n[workspace]\n",
            model = m.name.replace('\n', " "),
            name = toml_str(&crate_name),
        ),
    )?;
    let lock = dir.join("Cargo.lock");
    match root.map(|r| r.join("Cargo.lock")).filter(|l| l.is_file()) {
        Some(l) => {
            std::fs::copy(&l, &lock).map_err(io(&lock))?;
        }
        None => {
            // A stale lockfile from an overwritten crate would pin old versions.
            if lock.exists() {
                std::fs::remove_file(&lock).map_err(io(&lock))?;
            }
        }
    }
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

/// The `src/main.rs` of a crate written by [`build_crate_with`]: the
/// generated module's `job_from_json` handed to
/// `tgx_runtime::pipeline::binary_main`, the same pipeline, defaults,
/// output files and exit codes as `tgxc solve` (`lib` a path to the
/// generated module or a crate re-exporting it).
pub fn main_source(lib: &str, model: &str) -> String {
    format!(
        r#"//! Solves the `{model}` problem for a data file.
//!
//! Usage: `cargo run --release -- DATA.json [-o DIR] [--step H] [--time-limit S] …`
//! (`--help` lists every option).
//!
//! The same pipeline, defaults, files (`solution.json`, `trajectory.csv`,
//! `route.svg` in `DIR`, default `solution`) and exit codes as
//! `tgxc solve`: 0 converged and verified, 1 data or file error, 2 usage
//! error, 3 not verified, 4 the solve stopped with an error, 5 verified at
//! an iteration or time limit, 6 the objective diverges.

fn main() -> std::process::ExitCode {{
    tgx_runtime::pipeline::binary_main({lib}::job_from_json)
}}
"#
    )
}

/// `tgxc build MODEL.tgx -o DIR [--force] [--runtime-path DIR |
/// --runtime-version VER]`; returns the exit code.
pub fn cli_build(args: &[String]) -> i32 {
    const USAGE: &str =
        "usage: tgxc build MODEL.tgx -o DIR [--force] [--runtime-path DIR | --runtime-version VER]";
    let mut model = None;
    let mut out = None;
    let mut opts = CrateOptions::default();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "-o" | "--out" => out = it.next().cloned(),
            "-f" | "--force" => opts.overwrite = true,
            "--runtime-path" => match it.next() {
                Some(p) => opts.runtime = RuntimeDep::Path(PathBuf::from(p)),
                None => {
                    eprintln!("error: --runtime-path needs a directory\n{USAGE}");
                    return 2;
                }
            },
            "--runtime-version" => match it.next() {
                Some(v) => opts.runtime = RuntimeDep::Version(v.clone()),
                None => {
                    eprintln!("error: --runtime-version needs a version\n{USAGE}");
                    return 2;
                }
            },
            s if s.starts_with('-') => {
                eprintln!("error: unknown option `{s}`\n{USAGE}");
                return 2;
            }
            s => model = Some(s.to_string()),
        }
    }
    let (Some(model), Some(out)) = (model, out) else {
        eprintln!("{USAGE}");
        return 2;
    };
    if let RuntimeDep::Path(p) = &opts.runtime {
        if !is_runtime_dir(p) {
            eprintln!(
                "error: {} is not tgx-runtime's directory (no Cargo.toml naming tgx-runtime)",
                p.display()
            );
            return 1;
        }
    }
    match build_crate_with(&model, &out, &opts) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths() {
        let r = |a: &str, b: &str| relative_path(Path::new(a), Path::new(b));
        assert_eq!(
            r("/w/out/crate", "/w/runtime"),
            PathBuf::from("../../runtime")
        );
        assert_eq!(r("/w", "/w/runtime"), PathBuf::from("runtime"));
        assert_eq!(r("/tmp/x", "/w/runtime"), PathBuf::from("../../w/runtime"));
        assert_eq!(r("/w", "/w"), PathBuf::from("."));
    }

    #[test]
    fn runtime_dependency_lines() {
        let tmp = std::env::temp_dir();
        let (line, root) = runtime_dependency(&tmp, &RuntimeDep::Version("0.3".into()));
        assert_eq!(
            line,
            "tgx-problem = \"0.3\"\ntgx-runtime = { version = \"0.3\", optional = true }"
        );
        assert_eq!(root, None);
        // A path that is not there falls back to the version of this crate.
        let (line, root) = runtime_dependency(
            &tmp,
            &RuntimeDep::Path(PathBuf::from("/nonexistent/tgx/runtime")),
        );
        assert_eq!(
            line,
            "tgx-problem = \"0.1\"\ntgx-runtime = { version = \"0.1\", optional = true }"
        );
        assert_eq!(root, None);
        // This workspace's runtime, relative to the output directory.
        let ws = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .canonicalize()
            .expect("workspace");
        let (line, root) = runtime_dependency(&ws.join("a").join("b"), &RuntimeDep::Auto);
        assert_eq!(
            line,
            "tgx-problem = { path = \"../../problem\" }\n\
             tgx-runtime = { path = \"../../runtime\", optional = true }"
        );
        assert_eq!(root, Some(ws));
    }
}
